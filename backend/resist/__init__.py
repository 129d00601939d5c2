"""Active-resistive training on the 4-cable leg robot of seed 001 (001_92baec9e5d9bf01c.txt)."""
