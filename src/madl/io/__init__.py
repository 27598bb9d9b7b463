"""Result files: strict JSON, time-series CSV with unit-tagged columns (``madl.io.trajectory`` and
``madl.io.folders`` hold the trajectory and study folders)."""

from madl.io.jsonio import dumps, jsonable, write_json
from madl.io.timeseries import read_timeseries, write_timeseries

__all__ = ["dumps", "jsonable", "write_json", "read_timeseries", "write_timeseries"]
