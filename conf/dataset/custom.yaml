# Your own data in the layout of docs/FORMAT.md: ipr-exp dataset=custom dataset.root=/path/to/data
# The simulate stage then only validates (ingests) the sequences.
name: custom
format: sim
root: ???
generate: false
train: [train/*]
id_test: [test/*]
ood_test: [ood/*]
