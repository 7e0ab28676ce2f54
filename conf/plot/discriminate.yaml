# Figures of a two-group comparison (raman_discriminate): the groups' means (Fig. 3.8), their difference,
# the discriminating regions with assigned peaks (Fig. 3.7), fitted peaks of each mean (Fig. 3.6), scores.
discriminating_regions:
  name: discriminating_regions
  max_labels: 12
group_means:
  name: group_means
  interval: sd196
mean_difference:
  name: mean_difference
  reference: null
fitted_peaks:
  name: fitted_peaks
  group: null
pca_scores:
  name: score_scatter
  space: pca
  x: 1
  y: 2
lda_scores:
  name: score_scatter
  space: lda
  x: 1
  y: 2
