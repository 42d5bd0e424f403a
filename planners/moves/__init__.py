"""Commanded moves (issue 20, part 2): move_l, move_c and move_j queued into a program that a
Cartesian block (the Cartesian TSS, the SAS or the hybrid SAS + TSS) executes segment by segment,
each from rest to rest."""
