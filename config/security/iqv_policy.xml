<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 permissions of the IQV node set, one enclave per node (/iqv/<node name>).
     Generate a keystore from it with: ros2 security generate_artifacts -k KEYSTORE -p iqv_policy.xml
     (docs/security.md). tests/nodes/test_security_policy.py checks it against the graph of a running node set.
     Topic names are relative to the namespace (here /), ~name is private to the node. -->
<policy version="0.2.0">
  <enclaves>
    <!-- the simulator (replace by the vessel driver on a real vessel) -->
    <enclave path="/iqv/vessel_sim">
      <profiles>
        <profile ns="/" node="vessel_sim">
          <topics publish="ALLOW">
            <topic>clock</topic>
            <topic>odom</topic>
            <topic>odom_true</topic>
            <topic>wrench_applied</topic>
            <topic>tf</topic>
            <topic>vessel_marker</topic>
            <topic>diagnostics</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>wrench_cmd</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- the reference stream -->
    <enclave path="/iqv/trajectory">
      <profiles>
        <profile ns="/" node="trajectory">
          <topics publish="ALLOW">
            <topic>reference</topic>
            <topic>reference_path</topic>
            <topic>reference_marker</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- the controller (IQV or CL) -->
    <enclave path="/iqv/iqv_controller">
      <profiles>
        <profile ns="/" node="iqv_controller">
          <topics publish="ALLOW">
            <topic>wrench_cmd</topic>
            <topic>controller/internals</topic>
            <topic>diagnostics</topic>
            <topic>~transition_event</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
            <topic>odom</topic>
            <topic>reference</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
            <!-- the lifecycle services (a managed node, docs/controller.md) -->
            <service>~change_state</service>
            <service>~get_state</service>
            <service>~get_available_states</service>
            <service>~get_available_transitions</service>
            <service>~get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- recorder_node (MCAP) -->
    <enclave path="/iqv/recorder">
      <profiles>
        <profile ns="/" node="recorder">
          <topics publish="ALLOW">
            <topic>diagnostics</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
            <topic>odom</topic>
            <topic>odom_true</topic>
            <topic>wrench_cmd</topic>
            <topic>wrench_applied</topic>
            <topic>reference</topic>
            <topic>reference_path</topic>
            <topic>controller/internals</topic>
            <topic>diagnostics</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- iqv-experiment's in-process node (the series it reports) -->
    <enclave path="/iqv/iqv_experiment">
      <profiles>
        <profile ns="/" node="iqv_experiment">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>odom</topic>
            <topic>odom_true</topic>
            <topic>controller/internals</topic>
            <topic>diagnostics</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
