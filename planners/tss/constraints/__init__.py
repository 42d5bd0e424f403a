"""Constraints of the trajectory scaling engine, one module each (seed eq. numbers in each)."""
