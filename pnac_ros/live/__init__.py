"""`pnac monitor`: a live view of the running graph."""
