# Middlebury stereo pairs: ipr-exp experiment=stereo_accuracy dataset=middlebury dataset.root=DIR
# DIR holds pair folders (im0.png, im1.png, disp0.pfm or disp0GT.pfm, calib.txt) or is one.
name: middlebury
format: middlebury
root: ???
generate: false
train: []
id_test: ["*"]
ood_test: []
