"""The paper's published numbers, transcribed once (Richert, Masaud, Macnab).

Units as the paper prints them (degrees where the paper uses degrees). Everything that the
package compares against, or builds a preset from, is read from here; nothing reads the paper
at run time.
"""

from __future__ import annotations

from types import MappingProxyType

#: Table 1: flexible-joint robot parameters (SI units).
TABLE1 = MappingProxyType(
    {
        "link_length_m": (0.343, 0.264),
        "link_center_of_mass_m": (0.159, 0.055),
        "link_mass_kg": (1.51, 0.87326),
        "link_inertia_about_com_kgm2": (39170.18e-6, 8082.84e-6),
        "rotor_equivalent_inertia_kgm2": (0.0111, 0.0085),
        "joint_stiffness_Nm_per_rad": (4.0, 4.0),
        "gear_ratio": (100, 80),
    }
)

#: Section 4.1: the platform.
PLATFORM = MappingProxyType(
    {
        "payload_kg": 0.54,
        "payload_com_from_joint2_m": 0.175,
        "torque_limit_Nm": 1.0,
        "encoder_sample_hz": 2000.0,
        "velocity_filter_omega_f_rad_s": 25.0 * 3.141592653589793,  # "omega_f = 25 pi"
        "velocity_filter_zeta": 0.707,
        "velocity_filter_text_cutoff_hz": 25.0,
        "natural_frequencies_hz_no_payload": (0.67, 3.7),
        "natural_frequencies_hz_with_payload": (0.5, 2.0),
        "trajectory_amplitude_deg": (23.0, 11.5),
        "trajectory_period_s": 20.0,
    }
)

#: Table 2: PID gains from Ziegler-Nichols tuning, per joint (joint 1, joint 2).
TABLE2 = MappingProxyType(
    {
        "pid_pretuned": {  # "PID tuned without payload"
            "Ku": (0.875, 3.0),
            "Pu_s": (1.6, 0.3),
            "Kc": (0.51, 1.8),
            "Ti": (0.8, 0.15),
            "Td": (0.20, 0.066),
        },
        "pid_tuned": {  # "PID tuned with payload"
            "Ku": (0.875, 3.0),
            "Pu_s": (2.2, 4.2),
            "Kc": (0.51, 1.8),
            "Ti": (1.1, 0.21),
            "Td": (0.28, 0.053),
        },
    }
)

#: Table 3: lambda_min(L), rows by payload (kg), columns by network frequency (Hz).
TABLE3 = MappingProxyType(
    {
        "frequencies_hz": (25.0, 50.0, 100.0, 200.0),
        "payloads_kg": (0.0, 0.5, 1.0),
        "lambda_min": ((-3.2e7, -565.0, 0.70, 1.9), (-78.0, 1.7, 1.9, 1.9), (-3.9, 1.9, 1.9, 1.9)),
        "gamma": 0.2,
        "nu": 2.0,
        "phi_norm_max": 0.1,
    }
)

#: Table 4: CMAC input ranges in degrees (joint 1, joint 2); desired signals share them.
TABLE4 = MappingProxyType(
    {
        "theta_deg": ((-143.0, 143.0), (-114.0, 114.0)),
        "theta_dot_deg_s": ((-57.0, 57.0), (-28.0, 28.0)),
        "theta_ddot_deg_s2": ((-17.0, 17.0), (-11.0, 11.0)),
        "quantization": 10,
        "memory": 40_000,
    }
)

#: Table 5 and section 4.5: the four network experiments and their reported results.
TABLE5 = (
    {"id": 1, "frequency_hz": 100.0, "update": "integrated", "layers": 150,
     "final_rms_deg": 1.36, "trials_to_converge": 120},
    {"id": 2, "frequency_hz": 100.0, "update": "delta", "layers": 200,
     "final_rms_deg": 1.18, "trials_to_converge": 50},
    {"id": 3, "frequency_hz": 50.0, "update": "integrated", "layers": 300,
     "final_rms_deg": 1.63, "trials_to_converge": None},
    {"id": 4, "frequency_hz": 50.0, "update": "delta", "layers": 400,
     "final_rms_deg": 0.871, "trials_to_converge": None},
)

#: Section 4.4: controller constants used in all experiments.
CONTROLLER = MappingProxyType(
    {"Lambda": 1.0, "G": (1.0, 1.0, 1.0), "gamma": 0.2, "nu": 2.0, "phi_norm_max": 0.1,
     "cmac_inputs": 14, "cmac_outputs": 6}
)

#: Fig. 3: the linear baselines on the real robot (with the 0.54 kg payload).
FIG3 = MappingProxyType(
    {
        "backstepping_rms_deg": 5.0,
        "pid_tuned_rms_deg": 8.2,
        "pid_pretuned": "unstable with the payload",
    }
)
