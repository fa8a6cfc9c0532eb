"""Run outputs: the contract's files, the coloured map and the self-contained HTML report."""

from pipeslam.report.html import rebuild_report
from pipeslam.report.outputs import report_dict, write_run_outputs

__all__ = ["rebuild_report", "report_dict", "write_run_outputs"]
