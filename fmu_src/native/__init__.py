"""Native FMUs: C per-step code with the device designed in Python at build time."""
