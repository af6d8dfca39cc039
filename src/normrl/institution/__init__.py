"""The abstract layer of normrl: institutions, norms and triples, and their YAML syntax."""

from normrl.institution.loader import institution_from_node, load_institution, parse_institution
from normrl.institution.model import Institution, Norm, Triple

__all__ = ["Institution", "Norm", "Triple", "institution_from_node", "load_institution",
           "parse_institution"]
