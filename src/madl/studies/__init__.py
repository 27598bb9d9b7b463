"""Studies: the same MADL question across link models, and the paper's case studies."""

from madl.studies.compare import ModelRow, compare_link_models

__all__ = ["ModelRow", "compare_link_models"]
