# Middlebury stereo pairs: ipr-exp experiment=stereo_accuracy dataset=middlebury dataset.root=DIR
# DIR holds pair folders (im0.png, im1.png, disp0.pfm or disp0GT.pfm, calib.txt) or is one.
name: middlebury
format: middlebury
# what reads a split: (root, patterns, split) -> sequences; point it at your own to read
# another layout without touching the pipeline
loader:
  _target_: ipr_exp.data.middlebury.load_middlebury_split
  _partial_: true
root: ???
generate: false
train: []
id_test: ["*"]
ood_test: []
