"""Two-arm peg-in-hole: a held peg inserted through the square hole of a held panel."""
