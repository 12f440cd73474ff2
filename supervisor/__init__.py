"""The supervisor and its tools: run control, output, studies, deployment; cli.py is the entry."""
