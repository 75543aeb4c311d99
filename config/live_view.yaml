# Settings of the live view (live_view / trackside --live-view), read by suspension_analysis.live.server.
# NETWORK RULE: the page is served on a loopback address only; any other host is refused.
live_view:
  host: 127.0.0.1           # loopback address to bind (127.0.0.1 or ::1)
  port: 8765                # TCP port of http://127.0.0.1:8765/
  poll_period_s: 0.5        # s, how often the page asks for new data
  window_s: 120.0           # s, longest stretch of the current lap the plots keep (a longer lap: its latest)
  plot_rate_hz: 10.0        # Hz, resolution of the lap plots (key numbers use every message)
  track_spacing_m: 2.0      # m, spacing of the track-map points
  track_max_points: 20000   # -, track-map points kept (oldest dropped): 40 km at 2 m
  gate_half_width_m: 25.0   # m, half width of the start/finish line (as the offline report)
  min_lap_s: 15.0           # s, crossings closer than this to the previous one are ignored
  moving_speed_mps: 0.5     # m/s, the start/finish line is where the car first moves this fast
  rate_window_s: 5.0        # s, window of the message rates shown in the status line
  run_jump_back_s: 1.0      # s, a topic's stamps going back by more than this start a new run (a looped replay)
