bipo_add_app(motion-joints)
