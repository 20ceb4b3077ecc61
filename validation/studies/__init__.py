"""Studies of what accuracy costs (cost), where each engine stops being stable (stability), and the hard
cases every engine must survive (hard_cases); report renders their tables, plots and summaries."""
