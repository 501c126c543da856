# Built-in track tracks/modena.yaml
name: modena
v_top_mps: null
