name: none
period_s: 30.0
sigma: {}
