# RaMPP: train on fresh-water and reference spectra, test on sea-water spectra (11 polymers).
name: split
key: water
train: [FW, ref]
test: [SW]
missing_class: error
