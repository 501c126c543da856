# Built-in track tracks/monteblanco.yaml: the real TUM Monteblanco line (tracks/NOTICE.md)
name: monteblanco
v_top_mps: null
