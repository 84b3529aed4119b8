"""The built-in hand descriptions (package data), loaded by name with
:func:`planner.hands.description.load_hand`:

- ``planar-two-finger.yaml``: the paper's Figure 12 / Example 3-8 hand;
- ``three-finger.yaml``: a Salisbury (Stanford/JPL) layout, three joints per finger;
- ``four-finger.yaml``: an Allegro-like hand, four joints per finger.
"""
