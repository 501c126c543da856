# Built-in track tracks/lvms.yaml
name: lvms
v_top_mps: null
