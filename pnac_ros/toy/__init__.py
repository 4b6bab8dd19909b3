"""The Figure 1 problem of the paper: the maths (figure1), its plot and its command."""
