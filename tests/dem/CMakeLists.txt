cor_add_test(test_dem SOURCES test_contact.cpp test_physics.cpp LIBS dem)
