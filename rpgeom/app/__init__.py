"""What a user runs: the command line, the reproduction of the thesis, stability maps and
figures.
"""
