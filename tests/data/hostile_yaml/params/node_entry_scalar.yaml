iqv_controller: 5
