# The paper's dataset (Sec. III): teleoperated on a TurtleBot 4; not public.
pairs_collected: 15083
pairs_used: 13000          # "about"
per_class:
  backward: 1152
  other: 2990              # "about", for each of the other classes
