"""The library of physical effects, one module per effect: its form at each kind of site.

An effect's form is a template (``hil_plant.models.compose``) for a site of a rig's equations: it has
the site's signature and reads its parameters and states by the global names (roles) its module
declares, bound to their positions when a rig's model is composed. The physical equations the forms
evaluate are in ``hil_plant.models.effects``; a rig attaches an effect by naming the form for each
of its sites and declaring the effect's parameters once, with their null values, physical bounds and
how the diagnosis fits them (``hil_plant.rigs.hst.effects``).

=========================  ==================================  =====================================
module                     sites                               effect id (``hil_plant.gap.effects``)
=========================  ==================================  =====================================
``valve_dead_band``        valve_opening                       valve_dead_band
``friction_stiction``      friction_excess, effect_states      friction_stiction
``load_valve_nonlinear``   load_flow                           load_valve_nonlinear
``piston_ripple``          displacement                        piston_ripple
``bulk_modulus``           port_stiffness                      bulk_modulus
``line_dynamics``          valve_port_pressures, port_flows    line_dynamics
``valve_dynamics``         spool_dynamics, spool_lag,          valve_dynamics
                           spool_rate
``supply_pressure_droop``  supply_pressure, pump_flow,         supply_pressure_droop
                           supply_stiffness, effect_states
``leakage_change``         leakage, leakage_conductances       leakage_change
``drive_current_noise``    drive_command                       drive_current_noise
``load_friction``          load_reaction, effect_states        load_friction
=========================  ==================================  =====================================
"""
