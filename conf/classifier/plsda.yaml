# PLS-DA: PLS regression onto one-hot class indicators, class = largest predicted indicator.
name: plsda
n_components: 5
