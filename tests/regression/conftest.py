# make_pins.py wrote data/ with the code as it was before the re-cut (kept for the record).
collect_ignore = ["make_pins.py", "make_pins_nodemo.py"]
