"""crane_sim: inverse dynamics and control of rotary cranes executing a prescribed load motion."""
