# The seed's figures (§3.5.4-3.5.5, Figs. 3.5-3.9) of one run: figure name -> plot component and parameters.
# Change one with plot.<figure>.<param>=..., drop one with ~plot.<figure>. Figures whose inputs the experiment
# lacks (e.g. discriminating regions for more than two groups) are skipped with the reason in figures.json.
spectra:
  name: spectra
  max_per_group: 2
  show: both             # raw and processed panels (processed only when there is no preprocessing)
group_means:
  name: group_means
  interval: sd196        # sd | sd196 (Fig. 3.8) | sem | none
  stack: true            # offset groups vertically (legible with many groups)
mean_difference:
  name: mean_difference
  reference: null        # null = the first group
pca_loadings:
  name: pca_loadings
  n_components: 3
lda_coefficients:
  name: lda_coefficients
  variance: 0.95
pca_scores:
  name: score_scatter
  space: pca
  x: 1
  y: 2
lda_scores:
  name: score_scatter    # Fig. 3.9
  space: lda
  x: 1
  y: 2
confusion_matrix:
  name: confusion_matrix
pie_charts:
  name: pie_charts       # Fig. 3.5
fitted_peaks:
  name: fitted_peaks     # Fig. 3.6, first group's mean unless group: is set
  group: null
peak_lookup:
  name: peak_lookup
  group: null
  positions: null        # cm^-1; null = the fitted peak centres, strongest first
  max_labels: 12
discriminating_regions:
  name: discriminating_regions   # Fig. 3.7; needs two groups (discriminate.groups)
  max_labels: 12
