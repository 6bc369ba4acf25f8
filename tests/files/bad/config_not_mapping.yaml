# Broken on purpose: a YAML list instead of a mapping
- plant: hst
