from flexmech.cli import command

command()
