"""Configuration files shipped with pipeslam: ``default.yaml`` and ``scenarios/*.yaml``."""
