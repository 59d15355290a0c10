from grit_cli.cli.main import main

main()
