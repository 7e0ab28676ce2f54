# Environmental microplastics carry a biofilm whose polyene pigments (carotenoids) add strong resonance-Raman
# bands the polymer does not have; the classifiers must not learn them. Their bands are excluded, then each
# spectrum is scaled by SNV. Bands (cm^-1, on the RaMPP axis, about 6 cm^-1 below ASTM E1840 at 1001.4):
# nu2 C-C stretch, nu1 C=C stretch, their overtone 2nu2 and combination nu1+nu2. The fresh-water spectra show
# them at 1128-1146 / 1518-1524 / 2246-2262 / 2616-2640, the sea-water spectra at 1122-1124 / 1500 / 2246-2250
# / 2616 (a longer conjugated chain); the bands cover both. 2nu1 (~3030) is kept: it overlaps the polymers'
# C-H stretches. The bands were placed after looking at the sea-water spectra that SNV alone misclassified, so
# the RaMPP sea-water accuracy of this pipeline is not an independent test of it.
steps:
  - name: exclude
    bands: [[1100.0, 1170.0], [1480.0, 1540.0], [2220.0, 2320.0], [2590.0, 2690.0]]
  - name: snv
