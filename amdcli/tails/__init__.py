"""Long-tail labelling (`amd label-tail`): the paper's three criteria, one module each.

prediction_error.py (Table 1: Top k% by a reference predictor's FDE), time_to_collision.py (Table 2:
lowest TTC), vehicle_state.py (Table 3: RA / RD / SLC / ST / Normal), top_k.py (the ranking rule),
label.py (per part -> tails.parquet), figures.py (Fig. 1 a-c). See docs/long-tail.md.
"""
