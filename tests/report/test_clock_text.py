"""The report's clock positions: CONTRACT.md's clock_deg (0 at 12 o'clock, 90 at 3) as h:mm."""

import pytest

from pipeslam.report.html import clock_text


@pytest.mark.parametrize(
    ("deg", "text"),
    [
        (0.0, "12:00"),
        (90.0, "3:00"),
        (180.0, "6:00"),
        (179.99, "6:00"),
        (269.9, "9:00"),
        (88.0, "2:56"),
        (359.9, "12:00"),
        (-30.0, "11:00"),
        (375.0, "12:30"),
    ],
)
def test_clock_text_rounds_to_the_minute_before_the_hour(deg, text):
    assert clock_text(deg) == text
