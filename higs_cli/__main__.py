from higs_cli.cli.app import main

main()
