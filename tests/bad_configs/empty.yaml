# expect: config is empty
# nothing here
