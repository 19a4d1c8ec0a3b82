cor_add_test(test_fitting_law SOURCES test_law.cpp test_table.cpp LIBS fitting)
cor_add_test(test_fitting_fit SOURCES test_fit.cpp test_export.cpp test_refit.cpp test_weights.cpp LIBS fitting)
cor_add_test(test_fitting_cli SOURCES test_cli.cpp LIBS fitting)
