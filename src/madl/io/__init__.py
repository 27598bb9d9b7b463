"""Result files: strict JSON, time-series CSV with unit-tagged columns, trajectory and study folders."""

from madl.io.jsonio import dumps, jsonable, write_json
from madl.io.timeseries import read_timeseries, write_timeseries
from madl.io.trajectory import load_trajectory, provenance, read_summary, save_trajectory, saved_config

__all__ = ["dumps", "jsonable", "write_json", "read_timeseries", "write_timeseries", "load_trajectory",
           "save_trajectory", "saved_config", "provenance", "read_summary"]
