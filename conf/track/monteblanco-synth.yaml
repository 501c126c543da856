# Built-in track tracks/monteblanco-synth.yaml
name: monteblanco-synth
v_top_mps: null
