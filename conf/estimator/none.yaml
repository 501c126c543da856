# No online noise estimate (the default).
name: none
