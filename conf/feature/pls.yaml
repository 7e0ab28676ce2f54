# PLS X scores (supervised; refit on every evaluation fold).
name: pls
n_components: 5
