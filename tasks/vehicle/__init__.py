"""The MAVLink vehicle target: link, PX4 dialect, NED frames, safety gate, offboard client and our SITL."""
