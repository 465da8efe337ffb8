from ipr_exp.cli import main

main()
