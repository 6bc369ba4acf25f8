# Broken on purpose: YAML that does not parse
plant: hst
params: {J_kgm2: [0.014
