# Built-in track tracks/oval.yaml
name: oval
v_top_mps: null
