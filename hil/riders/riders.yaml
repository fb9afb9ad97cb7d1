# Synthetic riders for the bench (hil/rider.py explains every formula).
#
# Eight able-bodied participants after the table of participants of the seed
# paper (Chen, Paez-Granados, Kadone, Suzuki, IROS 2020). The body measures are
# plausible stand-ins of the same kind (weight, height, BMI, xiphisternum-to-bar
# distance), not a copy of the published figures. `bmi` must agree with
# weight / height^2 to within 0.5.
#
# Per rider: asymmetry (lateral bias of the contact, + = the rider's left side
# presses harder), noise_std_adc (contact and tremor noise, ADC units), and
# optionally explicit overrides of the derived parameters (contact_sigma_m,
# gain, curvature, baseline_adc) or per-channel sensitivity multipliers.

mapping:
  bmi_ref: 22.0                 # kg/m^2, the "nominal" body
  weight_ref_kg: 70.0
  xiphisternum_ref_m: 0.19      # xiphisternum-to-bar distance of the nominal body
  sigma_ref_m: 0.040            # contact blob width (Gaussian sigma) of the nominal body
  sigma_bmi_exponent: 1.0       # sigma ~ (BMI / bmi_ref)^this
  sigma_xiphisternum_exponent: 0.5  # sigma ~ (xs / xs_ref)^this
  curvature_per_bmi: 1.0        # curvature = this * (BMI - bmi_ref) / bmi_ref
  gain_weight_exponent: 0.5     # gain = (weight / weight_ref)^this
  baseline_adc_per_kg: 1.5      # relaxed lean pressure at neutral, ADC units per kg
  min_sensitivity: 0.2          # floor of any sensor's sensitivity multiplier

riders:
  nominal:
    description: The nominal rider; with the nominal profile, intent reproduces the requested COP and pressure.
    weight_kg: 70.0
    height_m: 1.784
    bmi: 22.0
    xiphisternum_m: 0.19
    asymmetry: 0.0
    noise_std_adc: 1.0          # the ADC's own noise floor: a live sensor never reads exactly constant
    baseline_adc: 0.0
    gain: 1.0
    curvature: 0.0
  p1: {weight_kg: 62.0, height_m: 1.70, bmi: 21.5, xiphisternum_m: 0.17, asymmetry: 0.00, noise_std_adc: 8.0}
  p2: {weight_kg: 78.0, height_m: 1.78, bmi: 24.6, xiphisternum_m: 0.21, asymmetry: 0.06, noise_std_adc: 10.0}
  p3: {weight_kg: 55.0, height_m: 1.62, bmi: 21.0, xiphisternum_m: 0.15, asymmetry: -0.04, noise_std_adc: 6.0}
  p4: {weight_kg: 90.0, height_m: 1.83, bmi: 26.9, xiphisternum_m: 0.24, asymmetry: 0.03, noise_std_adc: 12.0}
  p5: {weight_kg: 68.0, height_m: 1.75, bmi: 22.2, xiphisternum_m: 0.19, asymmetry: -0.08, noise_std_adc: 9.0}
  p6: {weight_kg: 50.0, height_m: 1.58, bmi: 20.0, xiphisternum_m: 0.14, asymmetry: 0.05, noise_std_adc: 7.0}
  p7: {weight_kg: 84.0, height_m: 1.80, bmi: 25.9, xiphisternum_m: 0.22, asymmetry: -0.02, noise_std_adc: 11.0}
  p8: {weight_kg: 72.0, height_m: 1.68, bmi: 25.5, xiphisternum_m: 0.18, asymmetry: 0.08, noise_std_adc: 10.0}
