"""Drivers that publish joint references: Zenoh, CAN (CiA 402)."""
