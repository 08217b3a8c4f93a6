"""camnet's headless commands: ``python -m batch evaluate|optimise JOB.json --out DIR``."""
