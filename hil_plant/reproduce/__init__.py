"""Reproduction of the source papers' figures and stated numbers (``hil-plant reproduce``)."""
