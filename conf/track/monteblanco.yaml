# Built-in track tracks/monteblanco.yaml
name: monteblanco
v_top_mps: null
