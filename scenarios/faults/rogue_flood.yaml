description: >-
  rogue_sender at full bus rate: from 4 s another node floods the bus with 8000
  frames/s (a 1 Mbit/s bus full of 8-byte frames) on the controller's own command
  ids, every length from 0 to 8 bytes (Set_Input_Vel, Set_Axis_State and
  Clear_Errors of both drives). The controller latches can_foreign_command on the
  first, stops, and counts every frame (rx_foreign); its motion loop keeps its
  rate (each poll drains at most max_frames_per_poll).
vehicle: qolo
duration_s: 6
seed: 59
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - t_s: 4
    until_s: 5
    kind: rogue_sender
    rate_hz: 8000
    frames:
      - {id: 0x00D, data: ""}
      - {id: 0x02D, data: "00"}
      - {id: 0x007, data: "0800"}
      - {id: 0x027, data: "080000"}
      - {id: 0x018, data: "00000000"}
      - {id: 0x00D, data: "0000204100"}
      - {id: 0x02D, data: "000020410000"}
      - {id: 0x007, data: "08000000000000"}
      - {id: 0x00D, data: "0000204100000000"}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 0.004 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.004, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.45, from_s: 4}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.004}
