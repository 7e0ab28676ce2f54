# Discriminating regions (seed §3.5.4.3): PLS regression of a 0/1 group response on the intensities; the
# wavenumbers whose coefficients reach the threshold are the regions that tell the two groups apart.
name: discriminating_regions
groups: null             # {name_a: [labels...], name_b: [labels...]}; null = the data's two labels
n_components: 2          # PLS latent variables
threshold: 0.5           # with threshold_mode relative: fraction of the largest |coefficient|
threshold_mode: relative # relative | absolute (coefficient units)
scale: false             # standardise every wavenumber before PLS
min_width_cm: 0.0        # drop regions narrower than this (cm^-1)
