# bad input: a PSD file with a word in a row
# expect: {dir}/includes/bad_psd.csv:4, key 'gusts[0].psd_file': expected two numbers (PSD file for 'gusts[0].psd_file')
format: gustloads-deck/1
model: builtin:typical-section
flight:
  mach: 0.0
  tas_mps: 100.0
  density_kgm3: 1.225
gusts:
  - kind: continuous
    spectrum: tabulated
    psd_file: includes/bad_psd.csv
