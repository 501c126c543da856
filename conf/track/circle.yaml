# Built-in track tracks/circle.yaml
name: circle
v_top_mps: null
