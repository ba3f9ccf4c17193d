"""Closed-loop simulation of plants with HIGS controllers (discrete and continuous engines)."""
